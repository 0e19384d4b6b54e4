"""The MOOS apps we ship (each a MOOSApp: --help, --example, --interface)."""
