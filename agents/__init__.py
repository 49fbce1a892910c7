"""agents: the sensorimotor loop of the thesis's chapter 6 (Fig. 6.2).

A controller K (:mod:`agents.controllers`; learnt with the model: :mod:`agents.learning`) drives the
robot, an online world model
(:mod:`agents.model`, a ``worldmodels`` learner) predicts x_{t+1} from y_t, backward modelling gives the
virtual controller value y + v, and a presentation strategy (:mod:`agents.strategies`: passive,
middle, far, farlimit, faradapt) mixes it into the motor command. :mod:`agents.loop` runs R replicas
in one batch over a vectorised world (:mod:`agents.world`; :mod:`agents.fast` is its compiled path),
:mod:`agents.summary` and :mod:`agents.behaviour` turn traces (:mod:`agents.types`) into per-run measures,
:mod:`agents.checkpoint` saves and resumes a loop, :mod:`agents.rerun_log` holds every Rerun call,
:mod:`agents.compare` is the task of ``turni compare``. ``agents.rl`` wraps it all for stable-baselines3.
Choices where the thesis is ambiguous: docs/interpretation/loop.md.
"""
