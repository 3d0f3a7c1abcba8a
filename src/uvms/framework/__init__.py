"""The floor every stage stands on.

* :mod:`.stages` — the stage interfaces (:class:`~.stages.Controller`,
  :class:`~.stages.Sensing`, :class:`~.stages.Actuation`) and the ideal stages;
* :mod:`.forms` — the compiled loop's vocabulary: stage codes, named layouts, packers;
* :mod:`.config` — strict config types and per-DOF checks (through pydantic's
  validation context);
* :mod:`.specs` — what a stage kind declares about itself (:class:`~.specs.ControllerSpec`, ...);
* :mod:`.catalog` — kind → ``"module:attribute"``, imported only when a stage is built.

Nothing here imports a stage, the simulator, the scenario schema or a study.
"""
