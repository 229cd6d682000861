"""Training: workflow-guided exploration feeding DOMnet, and the BC+RL / pi_w-only baselines.

``train(TrainConfig(task="miniwob:login-user"), demos, "runs/login-user")`` runs the loop of ``wge.py``;
``evaluate(policy, "miniwob:login-user", episodes=500, seed0=2_000_000)`` measures a policy. Import the submodules
directly (``webagent.training.wge``); this package does not import torch on its own.
"""
