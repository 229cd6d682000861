"""Export: a trained policy -> an ONNX network (models/NAME.onnx) and a policy manifest (policies/NAME.json)."""

from webagent.export.onnx_export import ExportError, ParityReport, check_parity, export_onnx
from webagent.export.policy_export import PolicyNameError, export_policy

__all__ = ["ExportError", "ParityReport", "PolicyNameError", "check_parity", "export_onnx", "export_policy"]
