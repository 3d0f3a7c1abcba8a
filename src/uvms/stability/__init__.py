"""Stability of the sampled loop, one concept per module, around one :class:`~.loop.Loop`.

- :mod:`.loop`: the Loop of one DOF (law, gains, T, the plant's m and d), the laws.
- :mod:`.plant`: the UVMS linearised per DOF; exact zero-order-hold maps.
- :mod:`.linear`: the closed-loop matrix A_cl, its spectral radius, the Jury test.
- :mod:`.response`: the loop's time response, sample by sample.
- :mod:`.margins`: gain margins and the damping a loop needs.
- :mod:`.paper`: the paper's conditions, Eq. (14) and Eq. (22), and the PI reading of Eq. (11).
- :mod:`.coupled`: all DOFs at once with the full inertia.
- :mod:`.gains`: dtde, tdc and tde gains from a scenario's controller.
- :mod:`.scenario`: :func:`~.scenario.analyse`, the analysis of a built scenario.
- :mod:`.report`: its result, the content of ``stability.json``.
- :mod:`.summary`: the printed table.
- :mod:`.maps`: ρ maps and their figures.
- :mod:`.validation`: the nonlinear check across the predicted boundaries.

Nothing is imported here, so ``import uvms.stability.loop`` stays light.
"""
