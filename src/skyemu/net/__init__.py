"""Network: channel model (pure NumPy), MAC timing, simulated and emulated transports.

Lower layers (channel, mac) import only NumPy; they never import sim, viewer or cli.

Layer: may import ext, frames.
"""
