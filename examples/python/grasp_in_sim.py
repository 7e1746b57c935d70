"""Run one grasp in the simulation and read its outcome.

    python examples/python/grasp_in_sim.py

The simulated Mico approaches the paper's soda can (standing against a low rail that takes the
push), feels the touch through its joint torque sensors alone, regulates the push, closes and
lifts. The simulation knows the truth, so the outcome says whether the can was lifted and
whether the controller really felt it. The arm first gets a quick calibration.
"""

from __future__ import annotations

import tactile_grasp as tg

# 1. Calibrate: 20 s of free motion, the physics model fitted to it.
data = tg.Sim.collect_free_motion(20.0, seed=0)
model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])

# 2. Grasp: a bundled scene (tg.Sim.object_names() lists them), a seed for the start pose and
#    the sensor noise; the whole episode runs in Rust.
#    The paper's closing rule: regulate the force until it settles, then close (the default
#    `latched` closes at the first contact).
params = tg.ControllerParams.named("default").replace({"closing.rule": "regulated"})
sim = tg.Sim("soda_can_backstop", seed=3)
ctrl = tg.TactileController(model, params, rate_hz=sim.control_rate_hz)
run = sim.run_grasp(ctrl, max_time=40.0)  # record="grasp.mcap" also writes it for Foxglove

# 3. The outcome: the simulation's verdict and what the controller felt.
o = run["outcome"]


def s(t: float | None) -> str:
    return "never" if t is None else f"{t:.2f} s"


print("controller's last status:", run["final_status"])
print("true first contact:      ", s(o["true_contact_time_s"]))
print("contact detected:        ", s(o["detected_contact_time_s"]))
print("false contact:           ", o["false_contact"])
print("fingers closed at:       ", s(o["closing_time_s"]))
if o["window_estimated"] is not None:
    print(f"f_z before closing:       {o['window_estimated'][2]:.2f} N estimated, "
          f"{o['window_true'][2]:.2f} N true")
if o["mass_estimate_kg"] is not None:
    print(f"weighed in the hand:      {o['mass_estimate_kg']:.3f} kg (true {o['mass_true_kg']:.3f} kg)")
print("lifted and held:         ", o["success"])
print("tactile success:         ", o["tactile_success"])
# Every tick is in run["trace"]: t, wrench_estimated, wrench_true, status, ... (NumPy arrays).
