"""Offline boat bundles (issue 25): package on a laptop with internet, install on a Heron backseat without.

`package` writes the bundle, `manifest` hashes and checks it (and ships inside it as verify.py),
`wheels` fetches the core requirements' wheels per platform, `installed` checks a boat's venv.
"""
