"""A tiny world, a feature store, PQN on the batched env, an evaluation against a baseline: about three minutes
on a CPU. Run it as ``python examples/quickstart.py [FOLDER]``; it writes into FOLDER (default ``quickstart``).
"""

import sys
from pathlib import Path

from avos.dataset import open_world
from avos.env import EnvConfig, SearchVecEnv, load_tables
from avos.evaluation import evaluate_search
from avos.evaluation.tasks import make_test_tasks
from avos.perception.cache import CacheJob, cache_features
from avos.perception.training import train_classifier
from avos.synthetic.world import make_world
from avos.training import success_rate
from sb3_drqn import PQN

out = Path(sys.argv[1] if len(sys.argv) > 1 else "quickstart")

# 1. A tiny synthetic AVD-format world, a classifier trained on its product images, a store of GT proposals
make_world(out / "world", preset="tiny", seed=0)
world = open_world(out / "world")
train_classifier(out / "world" / "products", world, out / "classifier.pt", samples=4000, epochs=3)
cache_features(CacheJob(str(out / "world"), "gt", str(out / "classifier.pt"), str(out / "store")))

# 2. The batched env over the training scans (index observations: the network gathers the embedding rows)
venv = SearchVecEnv(load_tables(out / "store", split="train"), 32, seed=0, observation="index")

# 3. PQN with the shared recurrent dueling Q policy
model = PQN(
    "MultiInputLstmPolicy",
    venv,
    n_steps=16,
    gamma=0.95,
    exploration_steps=20_000,
    reward_scale=0.1,
    policy_kwargs={"layer_norm": True, "lookup_tables": venv.lookup.paths, "action_mask_key": "allowed"},
    seed=0,
)
model.learn(40_000)

# 4. The test scans' search tasks: the agent, then the random + threshold baseline on the same tasks
tasks, _ = make_test_tasks(world, "search", per_pair=10, seed=1)
test = load_tables(out / "store", split=None)
agent = success_rate(model, test, tasks, EnvConfig())
summary = evaluate_search(out / "store", tasks, ["random-threshold"], out / "eval", repeats_random=3)
baseline = summary.methods["random-threshold"]["all"]["success_rate"]
print(f"{len(tasks)} test tasks: ours {agent:.3f}, random + threshold {baseline:.3f}")
