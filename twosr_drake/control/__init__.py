"""Motion & Morphology control: the mode-switched MPC and the supervisor logic."""
