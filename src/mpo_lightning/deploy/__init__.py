"""Deployment: a trained model as an ONNX file (:mod:`.onnx`), fp32 or int8 (:mod:`.quantize`),
each checked against what it replaces before it is written."""
