"""The embedded generative gait model: fitted from mocap, sampled into walks."""
