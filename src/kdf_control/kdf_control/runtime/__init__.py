"""What the controller node decides at the rig's edge, as plain classes (pure Python): which
standard messages carry its inputs and outputs, the checks of what they bring, and the types
a topic's publishers offer against those the node takes."""
