"""Estimate the hand wrench from a log with a trained model, offline.

    python examples/python/estimate_from_log.py

A real arm's session arrives as a log: a ROS 2 bag of sensor_msgs/JointState (the torques in
`effort`) or a recording of this project. `tg.estimate` replays it through the controller's own
estimator and contact test. This example makes its log with a short simulated grasp, then
estimates from the files alone, as you would from your arm's bag.
"""

from __future__ import annotations

import numpy as np

import tactile_grasp as tg
from _common import out_dir

out = out_dir()

# 1. A trained model, saved as a file (with a real arm: trained on its free-motion bag).
data = tg.Sim.collect_free_motion(20.0, seed=0)
model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
model_file = out / "model_model-based.safetensors"
model.save(model_file)

# 2. A log: a grasp of the packed box, at most 15 s, recorded as MCAP.
log_file = out / "session.mcap"
sim = tg.Sim("box", seed=1)
run = sim.run_grasp(tg.TactileController(model), max_time=15.0, record=log_file)

# 3. Offline: the log and the model file, nothing else.
est = tg.estimate(log_file, model_file)
print(f"{log_file}: {len(est['t'])} samples at {est['rate_hz']:.0f} Hz")
for event in est["events"]:
    print(f"  {event['t']:8.3f} s  {event['kind']}")
contacts = [e for e in est["events"] if e["kind"] == "contact"]
touched = run["outcome"]["true_contact_time_s"]
if contacts and touched is not None:
    k = int(np.searchsorted(est["t"], contacts[0]["t"]))
    f, s = est["wrench_filtered"][k, :3], est["sigma_hand"][k, :3]
    print(f"contact confirmed {1e3 * (contacts[0]['t'] - touched):.0f} ms after the true touch; "
          f"f = {np.round(f, 2)} N, sigma {np.round(s, 2)} N")
