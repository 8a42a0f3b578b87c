"""Controllers: every policy that is designed rather than learned, behind one interface.

* :mod:`~agents.controllers.policy`: the policy interface (SB3's ``predict``) and zero current;
* :mod:`~agents.controllers.lqr`: LQR and LQR with steering feedforward (LQR-FF), and the gain
  scheduling every model-based controller shares;
* :mod:`~agents.controllers.lqg`: a Kalman filter on the noisy sensors feeding LQR-FF;
* :mod:`~agents.controllers.lqr_preview`: the optimal preview LQR;
* :mod:`~agents.controllers.mpc`: receding-horizon MPC on OSQP, causal and with preview;
* :mod:`~agents.controllers.passive`: the truck without actuators (no controller);
* :mod:`~agents.controllers.tandem_lqr`: LQR and LQR-FF for ``TruckRollTandem-v0``, designed on
  the tandem plant, their rollover and comfort weights exposed;
* :mod:`~agents.controllers.registry`: the baselines by name (:func:`make_baseline`; the tandem
  env's in ``TANDEM_BASELINES``, :func:`make_tandem_baseline`).

A new controller is one module here and one entry in the registry. Controllers import only
``truckroll_env`` and each other: no bound, no learning, no evaluation; their tuning sweeps live
in :mod:`agents.evaluation.baselines`.
"""
