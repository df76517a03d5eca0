"""The analysis layer: what the responses mean.

jumps          located jumps, hysteresis, the STD > Fs verdict
boundary_map   maps of the STD > Fs boundary and the impact regime over (Tp, zeta)
orbits         periodic orbits by shooting, Floquet multipliers
continuation   pseudo-arclength branches, folds, period doublings
coexistence    stable responses that neither sweep reaches
exact_boundary grazing (both flanks) and fold curves, the cusp: Tp*(zeta), Tp_g(zeta), Tp_b(zeta), critical damping
"""
