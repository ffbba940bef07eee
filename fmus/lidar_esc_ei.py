"""EIClassifier FMU: scan features in, the 3-scan majority Environment Index out."""

from pathlib import Path

from fmus.lidar_esc_fmi import LidarEscSlave
from models.ei_classifier import VotingEI, load_named_weights
from models.features import ScanFeatures
from models.thesis_tables import EI_OF_OD


class EIClassifier(LidarEscSlave):
    description = "Environment Index MLP (numpy inference, weights in resources) with 3-scan vote"
    scan_clocked = True

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        self.declare_feature_inputs()
        d("weights", "thesis", "parameter",
          description="'thesis' (the robot's network) or 'lidar-esc' (trained here); a change "
                      "takes effect at the next vote")
        d("n_votes", 3, "parameter", "fixed", min=1, description="scans per majority vote")
        d("tie", "smallest", "parameter", "fixed",
          description="a tied vote goes to the 'smallest' label (the robot's pred.py) or the "
                      "'latest'")
        d("EI", 0, "output", min=0, max=max(EI_OF_OD.values()),
          description="environment index 1..4 (0 before the first vote)")

    def _load(self):
        # Data files come from this instance's resources, never from a cached module's folder.
        data = Path(self.package_data("data"))
        self._loaded = self.weights
        return load_named_weights(self.weights, data)

    def exit_initialization_mode(self):
        self.model = VotingEI(self._load(), self.n_votes, self.tie)

    def do_step(self, current_time, step_size):
        self.check_scan_step(step_size)
        if self.weights != self._loaded:
            self.model.weights = self._load()
        f = ScanFeatures(self.R, self.I, self.beta, self.PN, self.FOV, self.valid)
        self.EI = self.model.step(f)
        return True
