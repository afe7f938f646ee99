"""c2ftp_export: trained torch checkpoints -> the ONNX bundle read by c2ftp_runtime."""
