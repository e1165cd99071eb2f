# Second stage of the shipped detector's recipe (scripts/train_detector.sh): continues from
# the first stage's weights with a fresh warm-up and cosine schedule at half the learning
# rate, and a wider horizontal stretch (real datasets come squeezed to 1:1 from 16:9, which
# narrows cones to 0.56 of their width). Half of the images are 2x2 mosaics of four training
# images' crops (train::augment_mosaic), and stage 3 then trains on whole images only (the
# "close-mosaic" schedule of YOLOX and YOLOv8): held-out real runs +0.007 to +0.032 over two
# seeds against the mosaics in stage 3, synthetic within 0.002 (docs/detector.md "Mosaics in
# stage 2, whole images in stage 3").
learning_rate: 0.0005
warmup_steps: 50
augment:
  aspect: 0.45
  mosaic_probability: 0.5
