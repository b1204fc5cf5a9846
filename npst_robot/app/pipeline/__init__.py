"""What the commands do, without argument parsing: training, evaluation, runs on the arm, HIL checks."""
