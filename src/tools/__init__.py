"""Command-line tools that read run outputs (traces, logs) and draw figures."""
