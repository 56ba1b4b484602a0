"""SMPL bodies: the model files (official or the open one that ships), the forward pass, body-part regions."""
