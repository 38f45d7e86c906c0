"""Cooperation layer: graph utilities, reference-frame consensus, max-distance consensus.

Pure numpy/numba; never imports rclpy (DESIGN.md section 2).
"""
