"""Validation shared by the capture readers: every bad value is reported as the first bad row
(0-based splat index) with its field, in one line, and the stored encodings (logit opacity, log
or linear scale, quaternion) are decoded here, once for all formats."""

import numpy as np
from scipy.special import expit

from dofsplat.errors import FirstBadRow

#: Largest standard deviation a capture may hold: its variance must stay a finite float32 (the
#: GPU's covariances are float32), 1.8e19 scene units, far past any real capture.
MAX_SCALE = float(np.sqrt(np.finfo(np.float32).max))
#: The log of MAX_SCALE (3DGS stores log-scales): about 44.4.
MAX_LOG_SCALE = float(np.log(MAX_SCALE))


class CaptureRows(FirstBadRow):
    """The first-bad-row checks of a capture file, with its encodings decoded."""

    def opacity_from_logit(self, field: str, logit: np.ndarray) -> np.ndarray:
        return expit(self.finite(field, logit))

    def scale_from_log(self, fields: list[str], log_scale: list[np.ndarray]) -> np.ndarray:
        """(N, len(fields)) standard deviations exp(log-scale); one whose exp would pass
        MAX_SCALE is a bad row (exp(710) is already inf in float64)."""
        columns = []
        for field, column in zip(fields, log_scale, strict=True):
            values = self.finite(field, column)
            self.check(values > MAX_LOG_SCALE, field,
                       f"log-scale above {MAX_LOG_SCALE:.1f}: its exp overflows (a standard "
                       f"deviation past {MAX_SCALE:.2g} scene units)")
            columns.append(np.exp(np.minimum(values, MAX_LOG_SCALE)))
        return np.stack(columns, axis=1)

    def linear_scale(self, fields: list[str], scale: np.ndarray) -> np.ndarray:
        """(N, 3) standard deviations stored as they are: finite, >= 0 and at most MAX_SCALE."""
        columns = []
        for field, column in zip(fields, np.asarray(scale).T, strict=True):
            values = self.finite(field, column)
            self.check(values < 0, field, "negative scale")
            self.check(values > MAX_SCALE, field,
                       f"scale above {MAX_SCALE:.2g}: its variance overflows float32")
            columns.append(values)
        return np.stack(columns, axis=1)

    def unit_quaternion(self, field: str, quaternion: np.ndarray) -> np.ndarray:
        """(N, 4) quaternions normalised to unit length; a zero one is a bad row."""
        q = np.asarray(quaternion, np.float64)
        # Divide by the largest component first: squares of tiny doubles would underflow.
        largest = np.max(np.abs(q), axis=1, keepdims=True)
        zero = ~(largest[:, 0] > 0)  # NaN rows are reported by their own finite() check
        q = q / np.where(zero[:, None], 1.0, largest)
        q /= np.where(zero[:, None], 1.0, np.linalg.norm(q, axis=1, keepdims=True))
        self.check(zero & np.all(np.isfinite(quaternion), axis=1), field,
                   "zero quaternion: no rotation")
        return np.where(zero[:, None], (1.0, 0.0, 0.0, 0.0), q)
