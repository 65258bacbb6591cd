// Topic names and the type binding of every IDL struct (services/idl/aosat_topics.idl) for the
// typed Writer<T>/Reader<T> of aosat/dds/entity.hpp. Names: aosat_<layer>_<STREAM>, with the
// stream names of the telemetry dictionary (tm: telemetry, gs: ground segment, rc: reconstruct,
// tw: twin).
#pragma once

#include "aosat/dds/entity.hpp"
#include "aosat_topics.h"

namespace aosat::dds {

#define AOSAT_DDS_TOPIC_TYPE(T)                                             \
  template <>                                                               \
  struct TopicTraits<T> {                                                   \
    static const dds_topic_descriptor_t* descriptor() { return &T##_desc; } \
  }

AOSAT_DDS_TOPIC_TYPE(aosat_topics_Hk);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_ImuSample);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_Adcs);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_PenSample);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_Skin);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventVibrator);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventGasjet);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventBead);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventPenCmd);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventDoor);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventExperiment);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventSpinCmd);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_EventLight);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_Image);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_TimeCorrPoint);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_TimeCorrelation);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_DecodeStats);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_Rejection);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_Health);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_SpinState);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_GrainTrack);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_BedProfile);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_PassReconstruction);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_TwinObservable);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_Anomaly);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_AnomalyRun);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_TwinRunStatus);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_ProductStatus);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_ReplayControl);
AOSAT_DDS_TOPIC_TYPE(aosat_topics_ReplayStatus);

#undef AOSAT_DDS_TOPIC_TYPE

namespace topic {
inline constexpr const char* kHk = "aosat_tm_HK";
inline constexpr const char* kImu = "aosat_tm_IMU";  // IMU_A and IMU_B, keyed by imu_id
inline constexpr const char* kAdcs = "aosat_tm_ADCS";
inline constexpr const char* kPen = "aosat_tm_PEN";
inline constexpr const char* kSkin = "aosat_tm_SKIN";
inline constexpr const char* kEventVibrator = "aosat_tm_EVENT_VIBRATOR";
inline constexpr const char* kEventGasjet = "aosat_tm_EVENT_GASJET";
inline constexpr const char* kEventBead = "aosat_tm_EVENT_BEAD";
inline constexpr const char* kEventPenCmd = "aosat_tm_EVENT_PEN_CMD";
inline constexpr const char* kEventDoor = "aosat_tm_EVENT_DOOR";
inline constexpr const char* kEventExperiment = "aosat_tm_EVENT_EXPERIMENT";
inline constexpr const char* kEventSpinCmd = "aosat_tm_EVENT_SPIN_CMD";
inline constexpr const char* kEventLight = "aosat_tm_EVENT_LIGHT";
inline constexpr const char* kImage = "aosat_tm_IMAGE";
inline constexpr const char* kTimeCorrPoint = "aosat_tm_TIMECORR";
inline constexpr const char* kTimeCorrelation = "aosat_gs_TIME_CORRELATION";
inline constexpr const char* kDecodeStats = "aosat_gs_DECODE_STATS";
inline constexpr const char* kRejection = "aosat_gs_REJECTION";  // the rejection log
inline constexpr const char* kHealth = "aosat_gs_HEALTH";
inline constexpr const char* kSpinState = "aosat_rc_SPIN_STATE";
inline constexpr const char* kGrainTrack = "aosat_rc_GRAIN_TRACK";
inline constexpr const char* kBedProfile = "aosat_rc_BED_PROFILE";
inline constexpr const char* kPassReconstruction = "aosat_rc_PASS_RECONSTRUCTION";
inline constexpr const char* kTwinObservable = "aosat_tw_OBSERVABLE";
inline constexpr const char* kTwinRunStatus = "aosat_tw_RUN_STATUS";
inline constexpr const char* kAnomaly = "aosat_gs_ANOMALY";
inline constexpr const char* kAnomalyRun = "aosat_gs_ANOMALY_RUN";
inline constexpr const char* kProductStatus = "aosat_gs_PRODUCT_STATUS";
// Playback of a stored pass (aosat replay): commands in, status out, keyed by pass id.
inline constexpr const char* kReplayControl = "aosat_gs_REPLAY_CONTROL";
inline constexpr const char* kReplayStatus = "aosat_gs_REPLAY_STATUS";
}  // namespace topic

}  // namespace aosat::dds
