<?xml version="1.0" encoding="UTF-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <BaseStepSize>0.0001</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="drivetrain" source="../../target/partners/drivetrain.fmu">
    </Simulator>
    <Simulator name="rotor" source="../../target/partners/flexible_rotor.fmu">
      <InitialValues>
        <InitialValue variable="lin_point"><Integer value="1"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="bearing_A" source="../../target/fmu/sabb_element.fmu">
    </Simulator>
    <Simulator name="bearing_B" source="../../target/fmu/sabb_element.fmu">
    </Simulator>
  </Simulators>
  <Connections>
    <VariableConnection>
      <Variable simulator="drivetrain" name="omega_s"/>
      <Variable simulator="bearing_A" name="omega_s"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="delta_A_x"/>
      <Variable simulator="bearing_A" name="delta_x"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="v_A_x"/>
      <Variable simulator="bearing_A" name="v_x"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="Ft_x"/>
      <Variable simulator="rotor" name="Ft_A_x"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="ct_xx"/>
      <Variable simulator="rotor" name="ct_A_xx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_xx"/>
      <Variable simulator="rotor" name="kt_A_xx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_xy"/>
      <Variable simulator="rotor" name="kt_A_xy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_xz"/>
      <Variable simulator="rotor" name="kt_A_xz"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="delta_A_y"/>
      <Variable simulator="bearing_A" name="delta_y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="v_A_y"/>
      <Variable simulator="bearing_A" name="v_y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="Ft_y"/>
      <Variable simulator="rotor" name="Ft_A_y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="ct_yy"/>
      <Variable simulator="rotor" name="ct_A_yy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_yx"/>
      <Variable simulator="rotor" name="kt_A_yx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_yy"/>
      <Variable simulator="rotor" name="kt_A_yy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_yz"/>
      <Variable simulator="rotor" name="kt_A_yz"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="delta_A_z"/>
      <Variable simulator="bearing_A" name="delta_z"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="v_A_z"/>
      <Variable simulator="bearing_A" name="v_z"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="Ft_z"/>
      <Variable simulator="rotor" name="Ft_A_z"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="ct_zz"/>
      <Variable simulator="rotor" name="ct_A_zz"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_zx"/>
      <Variable simulator="rotor" name="kt_A_zx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_zy"/>
      <Variable simulator="rotor" name="kt_A_zy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_A" name="kt_zz"/>
      <Variable simulator="rotor" name="kt_A_zz"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="drivetrain" name="omega_s"/>
      <Variable simulator="bearing_B" name="omega_s"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="delta_B_x"/>
      <Variable simulator="bearing_B" name="delta_x"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="v_B_x"/>
      <Variable simulator="bearing_B" name="v_x"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="Ft_x"/>
      <Variable simulator="rotor" name="Ft_B_x"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="ct_xx"/>
      <Variable simulator="rotor" name="ct_B_xx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_xx"/>
      <Variable simulator="rotor" name="kt_B_xx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_xy"/>
      <Variable simulator="rotor" name="kt_B_xy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_xz"/>
      <Variable simulator="rotor" name="kt_B_xz"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="delta_B_y"/>
      <Variable simulator="bearing_B" name="delta_y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="v_B_y"/>
      <Variable simulator="bearing_B" name="v_y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="Ft_y"/>
      <Variable simulator="rotor" name="Ft_B_y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="ct_yy"/>
      <Variable simulator="rotor" name="ct_B_yy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_yx"/>
      <Variable simulator="rotor" name="kt_B_yx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_yy"/>
      <Variable simulator="rotor" name="kt_B_yy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_yz"/>
      <Variable simulator="rotor" name="kt_B_yz"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="delta_B_z"/>
      <Variable simulator="bearing_B" name="delta_z"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="rotor" name="v_B_z"/>
      <Variable simulator="bearing_B" name="v_z"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="Ft_z"/>
      <Variable simulator="rotor" name="Ft_B_z"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="ct_zz"/>
      <Variable simulator="rotor" name="ct_B_zz"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_zx"/>
      <Variable simulator="rotor" name="kt_B_zx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_zy"/>
      <Variable simulator="rotor" name="kt_B_zy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="bearing_B" name="kt_zz"/>
      <Variable simulator="rotor" name="kt_B_zz"/>
    </VariableConnection>
  </Connections>
</OspSystemStructure>
