"""pi_n: DOMnet, its numpy featurizer, and the Policy wrapper. Import ``webagent.policies.featurize`` alone
(numpy only) where torch is absent; the torch parts live in ``domnet`` and ``neural_policy``."""
