import numpy as np

from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner
from reasoning.protocols import KnowledgeSource, Learner
from sim_world.office_map import OfficeMap


def test_kb_and_learner_fit_the_protocols(tiny_office: OfficeMap) -> None:
    kb = KnowledgeBase.load(tiny_office)
    assert isinstance(kb, KnowledgeSource)
    assert isinstance(IdleLearner(kb, np.random.default_rng(0)), Learner)
