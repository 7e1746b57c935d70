"""Put the controller in your own loop: you own the clock, the sensor read and the command.

    python examples/python/own_loop.py

`TactileController.step` is one control tick: joint angles, velocities and measured torques in,
joint velocities and a finger command out. Here the plant is the simulation, stepped by hand
(`Sim.step`); on a real arm it is your driver's read and write at the same rate.
"""

from __future__ import annotations

import tactile_grasp as tg

data = tg.Sim.collect_free_motion(20.0, seed=0)
model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])

sim = tg.Sim("soda_can_backstop", seed=3, control_rate_hz=1000)
ctrl = tg.TactileController(model, "default", rate_hz=1000.0)
obs = sim.reset()
status = ctrl.status
for _ in range(int(30.0 * sim.control_rate_hz)):  # at most 30 s of simulated time
    # The Mico reports one closure per finger; the controller closes both together.
    closure = float(obs["finger_closure"].mean())
    qd_cmd, finger = ctrl.step(obs["q"], obs["qd"], obs["tau_s"], t=obs["t"], finger_closure=closure)
    obs = sim.step(qd_cmd, finger)  # on a real arm: send qd_cmd and finger, read the next sample
    if ctrl.status != status:  # print each change of the grasp's state
        status = ctrl.status
        f = ctrl.wrench_filtered
        print(f"{obs['t']:7.3f} s  {status:<12} f = ({f[0]:+.2f}, {f[1]:+.2f}, {f[2]:+.2f}) N")
    # Stop once the simulation has judged the hold a success, or the attempt gave up.
    if sim.metrics["success"] or status in ("failed", "fault"):
        break
print("lifted and held:", sim.metrics["success"])
