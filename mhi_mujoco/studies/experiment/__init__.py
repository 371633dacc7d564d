"""A perceptual experiment (the paper's Table 2): its protocol, report and figure."""
