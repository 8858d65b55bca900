"""Reproductions of the paper's figures: Figure 3 maps (:mod:`.radius_map`), Figure 4 gait
panels (:mod:`.gait_panels`), the energy dependence (:mod:`.energy_scan`) and their PNGs
(:mod:`.plotting`, matplotlib Agg)."""
