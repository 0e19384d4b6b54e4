"""Launching missions on real Herons and the shoreside (``splash mission launch``) and the backseat
preflight checks (``splash mission preflight``)."""
