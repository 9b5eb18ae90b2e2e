"""The SOLD task families (Reach, Push, Pick), their rewards and target rules, and the id catalog."""
