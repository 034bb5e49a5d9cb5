"""Engine 2: cvxpy MPC builders (MPC (5)/(15)) and sound cell certificates over parameter boxes."""
