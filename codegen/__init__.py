"""tiltctl code generation: torch -> ONNX -> C for the PDP networks, CasADi -> C for the SMC law."""
