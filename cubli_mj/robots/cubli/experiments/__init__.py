"""The Cubli's seed experiments (see :mod:`cubli_mj.experiments`), one module per group, in this order:

* :mod:`.validation`: Bobrow §4.5, the model's validation simulations (Figs. 22-36, Poinsot trajectories);
* :mod:`.ch8`: Bobrow Ch. 8, the controller simulations (Figs. 63-65);
* :mod:`.ch9_feedback`: Bobrow §9.2-9.3, wheel-velocity against wheel-angle feedback, the sinusoidal yaw reference;
* :mod:`.ch9_disturbances`: Bobrow §9.1 and §9.4, disturbance rejection and linear against nonlinear;
* :mod:`.estimation`: Bobrow §9.1 with the estimators in the loop and a misaligned IMU;
* :mod:`.mirante`: Mirante et al. §4.5, the backstepping controller's three scenarios;
* :mod:`.attraction`: every controller's region of attraction (Bobrow Ch. 10, Mirante et al. §2-3), on fleets;
* :mod:`.robustness`: a Monte Carlo study of every controller on perturbed plants through the estimators.
"""

from cubli_mj.robots.cubli.experiments import (
    attraction,
    ch8,
    ch9_disturbances,
    ch9_feedback,
    estimation,
    mirante,
    robustness,
    validation,
)

EXPERIMENTS = [*validation.EXPERIMENTS, *ch8.EXPERIMENTS, *ch9_feedback.EXPERIMENTS, *ch9_disturbances.EXPERIMENTS,
               *estimation.EXPERIMENTS, *mirante.EXPERIMENTS, *attraction.EXPERIMENTS,
               *robustness.EXPERIMENTS]
