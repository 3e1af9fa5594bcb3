"""The live graph's and the bags' shared message layer: the topic contract, fixed-layout CDR, layouts, decoding."""
