"""Simulated HASEL plant node with a sensor model (noise, quantisation, latency).

It publishes what the real rig driver publishes."""
