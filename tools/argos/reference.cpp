// The robots of the ARGoS reference run (tools/argos/README.md): e-pucks that wander, turn away
// from what their proximity sensors see, and broadcast a short payload on the range-and-bearing
// radio every step while reading everything they hear. Less work than chapar's controllers (no
// tables, no decisions).
#include <argos3/core/control_interface/ci_controller.h>
#include <argos3/core/utility/logging/argos_log.h>
#include <argos3/core/utility/math/vector2.h>
#include <argos3/plugins/robots/e-puck/control_interface/ci_epuck_proximity_sensor.h>
#include <argos3/plugins/robots/generic/control_interface/ci_differential_steering_actuator.h>
#include <argos3/plugins/robots/generic/control_interface/ci_positioning_sensor.h>
#include <argos3/plugins/robots/generic/control_interface/ci_range_and_bearing_actuator.h>
#include <argos3/plugins/robots/generic/control_interface/ci_range_and_bearing_sensor.h>

using namespace argos;

class CChaparReference : public CCI_Controller {
public:
   void Init(TConfigurationNode&) override {
      m_pcWheels = GetActuator<CCI_DifferentialSteeringActuator>("differential_steering");
      m_pcProximity = GetSensor<CCI_EPuckProximitySensor>("epuck_proximity");
      m_pcRadioOut = GetActuator<CCI_RangeAndBearingActuator>("range_and_bearing");
      m_pcRadioIn = GetSensor<CCI_RangeAndBearingSensor>("range_and_bearing");
      m_pcPosition = GetSensor<CCI_PositioningSensor>("positioning");
   }

   void ControlStep() override {
      // Everything heard, read whole (chapar's robots decode every table they hear).
      UInt32 unHeard = 0;
      m_unHeardTotal += m_pcRadioIn->GetReadings().size();
      for(const auto& sPacket : m_pcRadioIn->GetReadings()) {
         for(size_t i = 0; i < sPacket.Data.Size(); ++i) unHeard += sPacket.Data[i];
      }
      // Away from whatever the proximity sensors see, else straight on.
      CVector2 cObstacle;
      for(const auto& sReading : m_pcProximity->GetReadings()) {
         cObstacle += CVector2(sReading.Value, sReading.Angle);
      }
      // The way it turns is kept until it is clear, so it does not rock at a wall.
      if(cObstacle.Length() > 0.1) {
         if(m_nTurn == 0) m_nTurn = cObstacle.Angle().GetValue() > 0.0 ? -1 : 1;
         m_pcWheels->SetLinearVelocity(-5.0 * m_nTurn, 5.0 * m_nTurn);
      }
      else {
         m_nTurn = 0;
         m_pcWheels->SetLinearVelocity(5.0, 5.0);
      }
      // A payload that changes every step: where it is, what it heard.
      const CVector3& cPos = m_pcPosition->GetReading().Position;
      CByteArray cData(m_pcRadioOut->GetSize(), 0);
      cData[0] = static_cast<UInt8>(unHeard);
      cData[1] = static_cast<UInt8>(++m_unSteps);
      cData[2] = static_cast<UInt8>(static_cast<SInt32>(cPos.GetX() * 10.0) & 0xFF);
      cData[3] = static_cast<UInt8>(static_cast<SInt32>(cPos.GetY() * 10.0) & 0xFF);
      m_pcRadioOut->SetData(cData);
   }

   // What each robot did, for a look at a run's log (run.sh keeps the logs with ARGOS_LOGS).
   void Destroy() override {
      const CVector3& cPos = m_pcPosition->GetReading().Position;
      LOG << GetId() << ": " << m_unSteps << " steps, heard " << m_unHeardTotal << " packets, at "
          << cPos.GetX() << ", " << cPos.GetY() << std::endl;
   }

private:
   CCI_DifferentialSteeringActuator* m_pcWheels = nullptr;
   CCI_EPuckProximitySensor* m_pcProximity = nullptr;
   CCI_RangeAndBearingActuator* m_pcRadioOut = nullptr;
   CCI_RangeAndBearingSensor* m_pcRadioIn = nullptr;
   CCI_PositioningSensor* m_pcPosition = nullptr;
   UInt32 m_unSteps = 0;
   /** 0 going straight, 1 turning left, -1 turning right. */
   SInt32 m_nTurn = 0;
   UInt64 m_unHeardTotal = 0;
};

REGISTER_CONTROLLER(CChaparReference, "chapar_reference")
