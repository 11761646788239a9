"""Learning on plain numpy arrays: cluster space, FIASco, baselines (batch SVM, NCM, SLDA, CEC,
FACT), ACS strategies. No MuJoCo; torch is imported only when CEC or FACT trains or predicts."""

from fiasco_sim.learning.acs import (
    STRATEGIES,
    BaseStrategy,
    RedistrictStrategy,
    StatisticStrategy,
    Strategy,
    UniformStrategy,
)
from fiasco_sim.learning.base import IncrementalClassifier
from fiasco_sim.learning.baselines import BatchSVMClassifier, NearestClassMeanClassifier
from fiasco_sim.learning.calibration import ThresholdCalibration, calibrate_threshold
from fiasco_sim.learning.cec import CECClassifier
from fiasco_sim.learning.clusters import ClassStatistics, ClusterSpace
from fiasco_sim.learning.fact import FACTClassifier
from fiasco_sim.learning.fiasco import (
    FIAScoClassifier,
    allocate_pseudo_exemplars,
    draw_pseudo_exemplars,
)
from fiasco_sim.learning.linear_svm import SOLVERS, LinearSVM
from fiasco_sim.learning.slda import StreamingLDAClassifier
from fiasco_sim.learning.strategy_registry import (
    make_strategy,
    register_strategy,
    strategy_names,
    strategy_spec,
)
from fiasco_sim.learning.synthetic import SyntheticFeatures
from fiasco_sim.learning.validation import NotFittedFiascoError

#: Every learner of the package, by its ``fscil --learners`` name (task files call the batch
#: SVM ``svm``); the contract tests check each one (``tests/test_contracts.py``).
LEARNER_CLASSES: dict[str, type[IncrementalClassifier]] = {
    "fiasco": FIAScoClassifier,
    "batch_svm": BatchSVMClassifier,
    "ncm": NearestClassMeanClassifier,
    "slda": StreamingLDAClassifier,
    "cec": CECClassifier,
    "fact": FACTClassifier,
}

__all__ = [
    "LEARNER_CLASSES",
    "STRATEGIES",
    "SOLVERS",
    "BaseStrategy",
    "BatchSVMClassifier",
    "CECClassifier",
    "ClassStatistics",
    "ClusterSpace",
    "FACTClassifier",
    "FIAScoClassifier",
    "LinearSVM",
    "NearestClassMeanClassifier",
    "NotFittedFiascoError",
    "RedistrictStrategy",
    "StatisticStrategy",
    "StreamingLDAClassifier",
    "Strategy",
    "SyntheticFeatures",
    "ThresholdCalibration",
    "UniformStrategy",
    "allocate_pseudo_exemplars",
    "calibrate_threshold",
    "draw_pseudo_exemplars",
    "make_strategy",
    "register_strategy",
    "strategy_names",
    "strategy_spec",
]
