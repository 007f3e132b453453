# SPDX-License-Identifier: MIT
# `restyle-replay`: play recordings into a stream, record streams to files (issue 4).
