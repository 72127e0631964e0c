"""The fast kinematics path: one stateful object on pinocchio that every module uses (thesis §1.2).

Taught in ``book/02_multibody.ipynb`` (which checks it against the from-scratch
:class:`adherent_lite.multibody.KinematicTree`). Design: ``docs/architecture.md`` ("The kinematics
fast path").

:class:`Kinematics` is updated once per configuration and then queried many times::

    kin = Kinematics.from_robot(icub())
    kin.update(H_base, s, nu)            # validates once, runs one pinocchio pass
    kin.frame_pose("l_sole"); kin.jacobian("l_sole"); kin.com(); kin.centroidal_momentum_matrix()

Everything is in the thesis' conventions: ``H_base`` = ᴵH_B, ``s`` in ``joint_names`` order, and the
system velocity is the **mixed** ν = [ᴵȯ_B; ᴵω_{I,B}; ṡ] of Eq. (1.2.16) unless a method is told
``representation="left"`` (ᴮν of Eq. 1.2.15, pinocchio's free-flyer velocity). 6D vectors are
[linear; angular]. pinocchio works with ᴮν = T ν, T = blockdiag(ᴵR_Bᵀ, ᴵR_Bᵀ, I_n)
(:func:`pinocchio_velocity`), so a mixed matrix is the pinocchio one times T (only the six base
columns change). :class:`PinocchioKinematics` keeps the stateless calls of
:class:`~adherent_lite.multibody.KinematicTree` (same names and errors) on top of it.

Modules: :mod:`~adherent_lite.kinematics.state` (:class:`Kinematics` and the conversions to
pinocchio's configuration and velocity), :mod:`~adherent_lite.kinematics.calls`
(:class:`PinocchioKinematics`).

>>> import numpy as np
>>> from adherent_lite.robots import icub
>>> kin = Kinematics.from_robot(icub()).update(np.eye(4), np.zeros(32))
>>> kin.jacobian("l_sole").shape, round(float(kin.com()[2]), 3)
((6, 38), -0.077)
"""

from adherent_lite.kinematics.calls import PinocchioKinematics
from adherent_lite.kinematics.state import Kinematics, pinocchio_configuration, pinocchio_velocity

__all__ = ["Kinematics", "PinocchioKinematics", "pinocchio_configuration", "pinocchio_velocity"]
