"""The odometry quantization limit cycle against its describing function."""
