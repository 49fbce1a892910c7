"""World models: feed-forward networks batched over R replicas, BACKPROP and backward modelling.

Public API (docs/design.md, "worldmodels: the public API")::

    spec = NetworkSpec(sizes=(4, 6, 1), activations=("tanh", "tanh"), bias=(True, True), bias_value=1.0)
    net = Network.init(spec, [np.random.default_rng(s) for s in seeds], init=0.1)
    learner = make_learner("backmodel-fullbp", net, LearnParams(eta=0.1, gamma=0.5))
    info = learner.learn(x, target)      # LearnInfo: v, iterations, error, hit_max
    res = shift(net, x, target, params)  # ShiftResult: v, iterations, ratio, hit_max
    learn_kernel(*learner.kernel_args(), X, T, active, V, ITER, ERR, HIT)  # from compiled callers
"""

import importlib.metadata

from worldmodels.kernels import learn_kernel
from worldmodels.network import ACTIVATIONS, Network, NetworkSpec
from worldmodels.params import RULES, LearnParams
from worldmodels.rules import KernelArgs, Learner, LearnInfo, make_learner
from worldmodels.shift import ShiftResult, shift

try:
    __version__ = importlib.metadata.version("turni-loop")  # the distribution's, declared in pyproject.toml
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - run from a source tree
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "ACTIVATIONS",
    "KernelArgs",
    "RULES",
    "LearnInfo",
    "LearnParams",
    "Learner",
    "Network",
    "NetworkSpec",
    "ShiftResult",
    "learn_kernel",
    "make_learner",
    "shift",
]
