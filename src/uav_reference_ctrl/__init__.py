"""Reference controller of the virtual leader: PD(+I) tracking, extreme-point
acceleration model and QP correction with OSQP. Pure numpy/scipy/osqp, no rclpy."""
