"""What the controller can know: the haptic and odometry clocks, the multirate quantized
sensors, the external tracker, and injected faults.
"""
