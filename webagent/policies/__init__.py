"""pi_n: DOMnet, its numpy featurizer, and the Policy wrapper. The featurisation modules (``featurize``,
``featurizer_config``, ``page_structure``, ``goal_units``, ``action_coding``) are numpy only, for where torch is
absent; the torch parts live in ``domnet`` and ``neural_policy``."""
