# Consecutive samples of several channels at one sample period, published by the
# simulation on `sample_blocks`: a rig's sample rate (5-20 kHz) in a hundred or so
# messages a second instead of one message a sample. Sample i of channel c is
# samples[c * count + i], taken round(i * sample_period * 1e9) ns after header.stamp.
# SI units (REP-103).

std_msgs/Header header     # stamp: sim time of the first sample of the block
uint64 first_index         # index of the first sample since the start (0, 1, ...): a block whose first_index is not the previous one's first_index + count follows lost samples
float64 sample_period      # s, time between consecutive samples
uint32 count               # samples per channel in this block
string[] channels          # channel names, e.g. "crankshaft/position", "flywheel/velocity", "rod_force"
string[] units             # unit of each channel, e.g. "rad", "rad/s", "N m", "N"
float64[] samples          # channel after channel: count samples of channels[0], then of channels[1], ...
