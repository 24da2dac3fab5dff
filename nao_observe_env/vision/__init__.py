"""The paper's visual pre-processing: HSV thresholds, image moments and the row encoding.
May import: nao_observe_env.geometry, hpcommon (and cv2)."""
