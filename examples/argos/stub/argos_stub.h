/*
 * A small stand-in for the parts of ARGoS 3's API that the endocrine ARGoS example uses, so
 * that the controllers and loop functions can be compiled (and type-checked) in CI without
 * ARGoS. The declarations copy ARGoS's signatures (ilpincy/argos3, src/core and
 * src/plugins/robots); the bodies do nothing useful. Never link a simulation against this.
 * tests/test_argos_example.py compiles the example against it with -Wall -Wextra -Werror.
 */
#ifndef ENDOCRINE_ARGOS_STUB_H
#define ENDOCRINE_ARGOS_STUB_H

#include <cmath>
#include <cstdint>
#include <iostream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace argos {

typedef double Real;
typedef uint8_t UInt8;
typedef int32_t SInt32;
typedef uint32_t UInt32;
typedef int64_t SInt64;
typedef uint64_t UInt64;

/* core/utility/configuration/argos_exception.h */
class CARGoSException : public std::runtime_error {
public:
   explicit CARGoSException(const std::string& str_what) : std::runtime_error(str_what) {}
   CARGoSException(const std::string& str_what, const std::exception& c_nested)
      : std::runtime_error(str_what + ": " + c_nested.what()) {}
};
#define THROW_ARGOSEXCEPTION(message) { std::ostringstream w; w << message; throw argos::CARGoSException(w.str()); }
#define THROW_ARGOSEXCEPTION_NESTED(message, nested) { std::ostringstream w; w << message; throw argos::CARGoSException(w.str(), nested); }

/* core/utility/logging/argos_log.h */
#define LOG std::cout
#define LOGERR std::cerr

/* core/utility/math/angles.h */
class CRadians {
public:
   CRadians() : m_f(0.0) {}
   explicit CRadians(Real f) : m_f(f) {}
   Real GetValue() const { return m_f; }
private:
   Real m_f;
};

/* core/utility/math/range.h */
template <typename T> class CRange {
public:
   CRange(const T& t_min, const T& t_max) : m_tMin(t_min), m_tMax(t_max) {}
   const T& GetMin() const { return m_tMin; }
   const T& GetMax() const { return m_tMax; }
private:
   T m_tMin, m_tMax;
};

/* core/utility/math/vector2.h, vector3.h, quaternion.h */
class CVector2 {
public:
   CVector2() : m_fX(0), m_fY(0) {}
   CVector2(Real f_x, Real f_y) : m_fX(f_x), m_fY(f_y) {}
   Real GetX() const { return m_fX; }
   Real GetY() const { return m_fY; }
private:
   Real m_fX, m_fY;
};
class CVector3 {
public:
   CVector3() : m_fX(0), m_fY(0), m_fZ(0) {}
   Real GetX() const { return m_fX; }
   Real GetY() const { return m_fY; }
   Real GetZ() const { return m_fZ; }
private:
   Real m_fX, m_fY, m_fZ;
};
class CQuaternion {
public:
   void ToEulerAngles(CRadians& c_z_angle, CRadians& c_y_angle, CRadians& c_x_angle) const {
      c_z_angle = c_y_angle = c_x_angle = CRadians();
   }
};

/* core/utility/datatypes/color.h */
class CColor {
public:
   CColor(UInt8 un_red = 0, UInt8 un_green = 0, UInt8 un_blue = 0, UInt8 un_alpha = 255)
      : m_r(un_red), m_g(un_green), m_b(un_blue), m_a(un_alpha) {}
   static const CColor WHITE, GRAY50, BLACK;
private:
   UInt8 m_r, m_g, m_b, m_a;
};

/* core/utility/datatypes/byte_array.h */
class CByteArray {
public:
   CByteArray() {}
   size_t Size() const { return m_vec.size(); }
   CByteArray& operator<<(UInt8 un_value) { m_vec.push_back(un_value); return *this; }
   CByteArray& operator>>(UInt8& un_value) { un_value = 0; return *this; }
   CByteArray& operator<<(float f_value) { (void)f_value; m_vec.resize(m_vec.size() + 4); return *this; }
   CByteArray& operator>>(float& f_value) { f_value = 0; return *this; }
   UInt8& operator[](size_t i) { return m_vec[i]; }
   const UInt8& operator[](size_t i) const { return m_vec[i]; }
private:
   std::vector<UInt8> m_vec;
};

/* core/utility/configuration/argos_configuration.h (ticpp's Element underneath) */
class TConfigurationNode {
public:
   std::map<std::string, std::string> Attributes;
   std::map<std::string, TConfigurationNode> Children;
};
inline bool NodeExists(TConfigurationNode& t_node, const std::string& str_tag) throw() {
   return t_node.Children.count(str_tag) > 0;
}
inline TConfigurationNode& GetNode(TConfigurationNode& t_node, const std::string& str_tag) {
   if (!NodeExists(t_node, str_tag)) THROW_ARGOSEXCEPTION("no node " << str_tag);
   return t_node.Children[str_tag];
}
inline bool NodeAttributeExists(TConfigurationNode& t_node, const std::string& str_attribute) {
   return t_node.Attributes.count(str_attribute) > 0;
}
template <typename T> void GetNodeAttribute(TConfigurationNode& t_node, const std::string& str_attribute, T& t_buffer) {
   std::istringstream is(t_node.Attributes.at(str_attribute));
   is >> t_buffer;
}
template <typename T> void GetNodeAttributeOrDefault(TConfigurationNode& t_node, const std::string& str_attribute,
                                                     T& t_buffer, const T& t_default) {
   if (NodeAttributeExists(t_node, str_attribute)) GetNodeAttribute(t_node, str_attribute, t_buffer);
   else t_buffer = t_default;
}
inline void GetNodeAttributeOrDefault(TConfigurationNode& t_node, const std::string& str_attribute,
                                      bool& b_buffer, const bool b_default) {
   b_buffer = NodeAttributeExists(t_node, str_attribute) ? t_node.Attributes[str_attribute] == "true" : b_default;
}

/* core/utility/math/rng.h */
class CRandom {
public:
   class CRNG {
   public:
      Real Uniform(const CRange<Real>& c_range) { return c_range.GetMin(); }
      UInt32 Uniform(const CRange<UInt32>& c_range) { return c_range.GetMin(); }
   };
   static CRNG* CreateRNG(const std::string& str_category) { (void)str_category; static CRNG c; return &c; }
};

/* core/control_interface/ci_sensor.h, ci_actuator.h, ci_controller.h */
class CCI_Sensor { public: virtual ~CCI_Sensor() {} };
class CCI_Actuator { public: virtual ~CCI_Actuator() {} };
class CCI_Controller {
public:
   virtual ~CCI_Controller() {}
   virtual void Init(TConfigurationNode& t_node) { (void)t_node; }
   virtual void ControlStep() {}
   virtual void Reset() {}
   virtual void Destroy() {}
   const std::string& GetId() const { return m_strId; }
   template <typename ACTUATOR_IMPL> ACTUATOR_IMPL* GetActuator(const std::string& str_type) {
      return dynamic_cast<ACTUATOR_IMPL*>(m_mapActuators.at(str_type));
   }
   template <typename SENSOR_IMPL> SENSOR_IMPL* GetSensor(const std::string& str_type) {
      return dynamic_cast<SENSOR_IMPL*>(m_mapSensors.at(str_type));
   }
   bool HasActuator(const std::string& str_type) const { return m_mapActuators.count(str_type) > 0; }
   bool HasSensor(const std::string& str_type) const { return m_mapSensors.count(str_type) > 0; }
protected:
   std::map<std::string, CCI_Actuator*> m_mapActuators;
   std::map<std::string, CCI_Sensor*> m_mapSensors;
   std::string m_strId;
};
#define REGISTER_CONTROLLER(CLASSNAME, LABEL) \
   extern "C" argos::CCI_Controller* ControllerMaker_##CLASSNAME() { return new CLASSNAME; }

/* plugins/robots/generic/control_interface */
class CCI_DifferentialSteeringActuator : public CCI_Actuator {
public:
   virtual void SetLinearVelocity(Real f_left_velocity, Real f_right_velocity) { (void)f_left_velocity; (void)f_right_velocity; }
};
class CCI_RangeAndBearingSensor : public CCI_Sensor {
public:
   struct SPacket {
      Real Range;             /* cm */
      CRadians HorizontalBearing;
      CRadians VerticalBearing;
      CByteArray Data;
      SPacket() : Range(0) {}
   };
   typedef std::vector<SPacket> TReadings;
   const TReadings& GetReadings() const { return m_tReadings; }
protected:
   TReadings m_tReadings;
};
class CCI_RangeAndBearingActuator : public CCI_Actuator {
public:
   size_t GetSize() const { return 0; }
   void SetData(const CByteArray& c_data) { (void)c_data; }
   void SetData(size_t un_idx, UInt8 un_value) { (void)un_idx; (void)un_value; }
   void ClearData() {}
};
class CCI_PositioningSensor : public CCI_Sensor {
public:
   struct SReading { CVector3 Position; CQuaternion Orientation; };
   const SReading& GetReading() const { return m_sReading; }
protected:
   SReading m_sReading;
};

/* plugins/robots/foot-bot/control_interface */
struct SStubValueAngle {
   Real Value;
   CRadians Angle;
   SStubValueAngle() : Value(0) {}
};
class CCI_FootBotProximitySensor : public CCI_Sensor {
public:
   typedef SStubValueAngle SReading;
   typedef std::vector<SReading> TReadings;
   const TReadings& GetReadings() const { return m_tReadings; }
protected:
   TReadings m_tReadings;
};
class CCI_FootBotLightSensor : public CCI_Sensor {
public:
   typedef SStubValueAngle SReading;
   typedef std::vector<SReading> TReadings;
   const TReadings& GetReadings() const { return m_tReadings; }
protected:
   TReadings m_tReadings;
};
class CCI_FootBotMotorGroundSensor : public CCI_Sensor {
public:
   struct SReading { Real Value; CVector2 Offset; SReading() : Value(0) {} };
   typedef std::vector<SReading> TReadings;
   const TReadings& GetReadings() const { return m_tReadings; }
protected:
   TReadings m_tReadings;
};

/* core/utility/datatypes/any.h */
class CAny {
public:
   template <typename T> explicit CAny(T* p) : m_p(p) {}
   void* m_p;
};
template <typename T> T any_cast(CAny& c_any) { return static_cast<T>(c_any.m_p); }

/* core/simulator: entities, space, loop functions, simulator */
struct SAnchor { CVector3 Position; CQuaternion Orientation; };
class CEmbodiedEntity { public: const SAnchor& GetOriginAnchor() const { return m_sAnchor; } private: SAnchor m_sAnchor; };
class CControllableEntity {
public:
   CCI_Controller& GetController() { return *m_pcController; }
private:
   CCI_Controller* m_pcController = nullptr;
};
class CFootBotEntity {
public:
   const std::string& GetId() const { return m_strId; }
   CEmbodiedEntity& GetEmbodiedEntity() { return m_cEmbodied; }
   CControllableEntity& GetControllableEntity() { return m_cControllable; }
private:
   std::string m_strId;
   CEmbodiedEntity m_cEmbodied;
   CControllableEntity m_cControllable;
};
class CSpace {
public:
   typedef std::map<std::string, CAny> TMapPerType;
   TMapPerType& GetEntitiesByType(const std::string& str_type) { return m_mapTypes[str_type]; }
   UInt32 GetSimulationClock() const { return 0; }
private:
   std::map<std::string, TMapPerType> m_mapTypes;
};
class CLoopFunctions {
public:
   virtual ~CLoopFunctions() {}
   virtual void Init(TConfigurationNode& t_tree) { (void)t_tree; }
   virtual void Reset() {}
   virtual void Destroy() {}
   virtual void PreStep() {}
   virtual void PostStep() {}
   virtual bool IsExperimentFinished() { return false; }
   virtual void PostExperiment() {}
   virtual CColor GetFloorColor(const CVector2& c_pos_on_floor) { (void)c_pos_on_floor; return CColor(); }
   CSpace& GetSpace() { return m_cSpace; }
private:
   CSpace m_cSpace;
};
#define REGISTER_LOOP_FUNCTIONS(CLASSNAME, LABEL) \
   extern "C" argos::CLoopFunctions* LoopFunctionsMaker_##CLASSNAME() { return new CLASSNAME; }
class CSimulator {
public:
   static CSimulator& GetInstance() { static CSimulator c; return c; }
   UInt32 GetRandomSeed() const { return 0; }
};

}  // namespace argos

#endif
