"""Flow-matching imagination of full semantic maps (GOAL, paper sections 3-4).

``dit`` (the velocity model), ``conditional`` (independent-coupling ablation),
``checkpoint`` (loading official and own checkpoints), ``coupling`` (X0/X1 pairs),
``crop`` (the epsilon crop), ``data`` (training batches), ``train`` (the trainer),
``sampler`` (Euler ODE), ``imagine`` (``Imaginer``/``PriorOnlyImaginer``, the contract).
Torch is imported by the submodules, not here.
"""
