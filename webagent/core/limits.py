"""The outer bounds of any run, whatever a manifest or a caller asks for: no task needs more, and a bigger number
is a typo or a manifest written to keep an agent busy on someone's site. One definition for the manifest, the
runtime and the CLI (which states them in ``--help`` without importing numpy or ONNX Runtime)."""

# The step limit of an episode or run when nobody gives one: environments, site specs and exported manifests.
# (Training reads its episodes' limit from the demos: webagent.training.step_limits.)
DEFAULT_MAX_STEPS = 10
MAX_STEPS_LIMIT = 1000
MAX_SECONDS_LIMIT = 3600.0
