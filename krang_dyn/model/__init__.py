"""The model layer: URDF loading and checks, the rolling base, the quasi-velocity model, the robot.

Data flow: :mod:`.urdf` (Pinocchio model with a planar root, wheel geometry) ->
:mod:`.rolling_base` (coordinates, the speed map ``S`` and the rolling
constraints ``G``) -> :mod:`.quasi_velocity` (a Pinocchio model whose velocity
is the speed vector ``u``) -> :mod:`.robot` (the reduced terms ``A``, ``C``,
``Q``, ``B``, ``J``).
"""
