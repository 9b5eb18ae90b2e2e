"""Building blocks shared by every SOLD manipulation task: scene, sampling, colours, rendering."""
