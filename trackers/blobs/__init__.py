"""The three-layer skin-colour blob tracker of report section 2.3."""
