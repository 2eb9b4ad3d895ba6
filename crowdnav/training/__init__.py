"""What ``crowdnav train`` runs: the learned models trained to a stopping rule,
resumably, into ``models/`` with a MANIFEST (see :mod:`crowdnav.training.manifest`)."""
