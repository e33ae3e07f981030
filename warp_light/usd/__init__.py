"""The USD layer: composed stages to plain arrays and GL parameters, and back. Never imports warp."""
