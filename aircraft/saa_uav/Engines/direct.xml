<?xml version="1.0"?>
<!-- Thrust is the engine's power input (see saa_uav_motor.xml). -->
<direct name="Direct">
</direct>
