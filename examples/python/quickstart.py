"""The README's Python example: run the room, plot it, save the policy,
then sweep 2 plants x 3 seeds on Ray.

    pip install ./python matplotlib 'ray>=2.9'
    cargo xtask fmus                      # models/<id>.fmu
    python examples/python/quickstart.py  # from the repository's root
"""

import sys
from pathlib import Path

import qimpc

models = Path(sys.argv[1] if len(sys.argv) > 1 else "models")

# The main job, as `qimpc-cosim --fmu models/room.fmu --seeds 2 --steps 50`.
run = qimpc.run(models / "room.fmu", seeds=2, steps=50, progress=True)
print(run)
print("J_cl per seed:", run.j_cl)
print(run.trajectory[["seed", "time", "T1", "P1"]][:3])

run.plot().savefig("room.png")
run.policy.save("room-policy.json")
policy = qimpc.Policy.load("room-policy.json")
print("controls at 20 degC everywhere:", policy.act([20.0, 20.0, 20.0]))

# Two plants x three seeds: six rows, one per plant and seed.
table = qimpc.sweep(
    {"fmu": [models / "room.fmu", models / "tracking.fmu"]},
    backend="ray",
    workers=2,
    seeds=3,
    steps=20,
)
for row in table:
    print(Path(row["fmu"]).stem, row["seed"], f"J_cl = {row['j_cl']:.4f}")
