# Checkpoint size of a CSPC Humanoid-v5 run after its 3000-step warm-up (global memory 1e6, paper settings),
# in-RAM storage vs memmap storage. Run from the chdrl checkout with PYTHONPATH set.
set -e
OUT=${OUT:-/tmp/chdrl-checkpoint-size}
rm -rf $OUT; mkdir -p $OUT
for st in memory memmap; do
  ${CHDRL:-chdrl} train recipes/cspc_humanoid.yaml total_steps=3000 coop.warmup_steps=3000 \
     agents.sac.compile=false memory.storage=$st --run-dir $OUT --run-name h_$st --no-progress > $OUT/$st.log 2>&1
  echo "storage=$st checkpoint files:"; ls -l $OUT/h_$st/checkpoints/*.pt
  du -sh --apparent-size $OUT/h_$st/checkpoints/*.pt
  [ -d $OUT/h_$st/checkpoints/memory ] && { echo "memmap folder (apparent / on disk):"; du -sh --apparent-size $OUT/h_$st/checkpoints/memory; du -sh $OUT/h_$st/checkpoints/memory; }
done
