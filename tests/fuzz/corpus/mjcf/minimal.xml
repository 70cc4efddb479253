<mujoco><worldbody><body><joint/><geom size="0.1"/></body></worldbody></mujoco>
