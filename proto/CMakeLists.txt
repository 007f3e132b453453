# SPDX-License-Identifier: MIT
# Placeholder until the library format lands (restyle_proto).
